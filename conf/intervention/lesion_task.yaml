# lesion the task subnetwork: the selected units' incoming row, bias and outgoing column are redrawn from
# N(mean, std) of the whole original matrix or vector, layer 1 first, then layer 2; actor only
defaults:
  - intervention_schema
  - _self_

name: lesion_task
# the selection (tau, num_states, states_seed, min_std, layers, pick_seed) is the schema's
# (selfexp.config.InterventionConfig, defaults from selfexp.subnet.settings)
# N = min(40, |self|, |task|) per layer (the authors' n_pick)
max_units: 40
