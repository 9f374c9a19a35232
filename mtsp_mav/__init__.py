"""mtsp-mav: plan, upload and supervise UAV intercepts of moving targets over MAVLink."""
