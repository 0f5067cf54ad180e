# freeze the self subnetwork: the selected units' incoming weight rows and biases never move during the transfer
# (their outgoing weights, the head and the critic train); as many units per layer as the task pool allows
defaults:
  - intervention_schema
  - _self_

name: freeze_self
# selection, as the analysis app computes subnetworks (the authors' tau 0.70)
tau: 0.7
num_states: 50000
states_seed: 0
min_std: 1.0e-5
# null = every hidden layer
layers: null
# N = min(|self|, |task|) per layer
max_units: null
pick_seed: 0
