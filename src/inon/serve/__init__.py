"""Answers for a running robot: the HTTP service (`inon serve`), its web page, and the ROS 1
node (`inon ros`), all thin over one loaded `inon.predict.Predictor`.

- `app.create_app`: the FastAPI application (versioned endpoints under /v1, the page at /);
- `security`: access token and upload size limit (ASGI middleware);
- `metrics`: request counts and latency histograms in Prometheus' text format;
- `uploads`: multipart uploads -> scans, with one clear message for a bad upload;
- `card`: the model card; `images`: the colour and depth change pictures the page shows;
- `samples`: simulated sample trials for the page;
- `ros`: the ROS 1 node (rospy from Debian's packages).
"""
