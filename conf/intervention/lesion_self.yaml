# lesion the self subnetwork: the selected units' incoming row, bias and outgoing column are redrawn from
# N(mean, std) of the whole original matrix or vector, layer 1 first, then layer 2; actor only
defaults:
  - intervention_schema
  - _self_

name: lesion_self
tau: 0.7
num_states: 50000
states_seed: 0
min_std: 1.0e-5
layers: null
# N = min(40, |self|, |task|) per layer (the authors' n_pick)
max_units: 40
pick_seed: 0
