# no intervention: an ordinary training run, or (with source=...) a transfer of the unchanged source model
defaults:
  - intervention_schema
  - _self_

name: none
