# /etc/quadnav/perception.yaml: perception_service on the Jetson TX2 (quadnav-perception.service).
# Empty: every key at its default, both policies on, the shipped models from
# <bindir>/../share/quadnav/models (cmake --install puts them there). `perception_service --help`
# lists the keys; docs/perception.md says what each does. Check an edit with
#   perception_service --config /etc/quadnav/perception.yaml --check
# For example, your own checkpoints:
# nav_model: /opt/quadnav/models/nav_policy.pt
# foothold_model: /opt/quadnav/models/foothold_policy.pt
