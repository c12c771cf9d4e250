# /etc/quadnav/sim.yaml: sim_service on a simulation host (quadnav-sim@<domain>.service).
# Empty: every key at its default (docs/sim.md). `quadnav bench --configs-only` writes the file
# a benchmark worker gets; check an edit with
#   sim_service --config /etc/quadnav/sim.yaml --check
