# view_node defaults (apf_view): Foxglove WebSocket + live page. The launch files set address,
# token and the two ports from their view_* arguments. Keys are /**/<node> so they also apply
# under a namespace.
/**/view_node:
  ros__parameters:
    image_rate_hz: 5.0          # images to Foxglove at most this often [Hz]
    page_rate_hz: 10.0          # the page's state push rate [Hz]
    page_image_rate_hz: 5.0     # the page's JPEG at most this often [Hz]
    page_image_topic: apf/debug_image
    jpeg_quality: 70
    page_image_max_width_px: 640
    service_timeout_s: 3.0
