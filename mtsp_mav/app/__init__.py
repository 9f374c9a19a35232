"""The application on top: the closed-loop supervisor, its wiring, the command line and the views."""
