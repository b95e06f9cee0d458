"""Camera driver, red/green HSV detector to metric floor poses, fake camera."""
