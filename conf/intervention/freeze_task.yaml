# freeze the task subnetwork: the selected units' incoming weight rows and biases never move during the transfer
# (their outgoing weights, the head and the critic train); as many units per layer as the self pool allows
defaults:
  - intervention_schema
  - _self_

name: freeze_task
# the selection (tau, num_states, states_seed, min_std, layers, pick_seed) is the schema's
# (selfexp.config.InterventionConfig, defaults from selfexp.subnet.settings)
# N = min(|self|, |task|) per layer
max_units: null
