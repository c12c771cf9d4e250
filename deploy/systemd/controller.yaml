# /etc/quadnav/controller.yaml: controller_service on the Upboard (quadnav-controller.service).
# Empty: every key at its default (docs/controller.md, "Config keys"). Check an edit with
#   controller_service --config /etc/quadnav/controller.yaml --check
# The default joint gains are the simulator's; a controller driving the robot's own motors
# uses the real ones:
# joint_gains: real
