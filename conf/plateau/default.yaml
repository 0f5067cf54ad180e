# the plateau rule of the paper's S9; budgets and thresholds are set per profile
defaults: [plateau_schema, _self_]
rel_change: 0.05
std_coeff: 1.0
max_retries: 2
# revert (the paper) or accept (what the authors' code did after the last failed retry)
on_fail: revert
