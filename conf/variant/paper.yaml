# What the paper's text specifies (Methods, S6).
defaults:
  - variant_schema
  - _self_

name: paper
# §S6: "target-defined subnetworks"
subnetwork_side: target
# each checkpoint's persistence from the match with its predecessor (the first one: its successor)
checkpoint_matching: one_sided
