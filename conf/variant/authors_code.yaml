# What the authors' notebooks did (docs/authors_code.md).
defaults:
  - variant_schema
  - _self_

name: authors_code
# Transition_persistence.ipynb: "self = largest source block"
subnetwork_side: source
# MAPS_acrossruns: t matched with t-1 and t+1 (t+1, t+2 / t-1, t-2 at the ends), scores averaged
checkpoint_matching: two_neighbour
