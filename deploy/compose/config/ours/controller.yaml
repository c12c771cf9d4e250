# controller_service config for policy ours, written by deploy/compose/generate; regenerate, do not edit
clock: sim
estimator: ground_truth
