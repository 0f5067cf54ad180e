"""Subnetwork selection, shared by the analysis app, the interventions and the monitor.

- `settings`: SelectionSettings (tau, states, min_std, layers), its defaults and checks
- `activations`: hidden activations, dead units, z-scores and cosine co-activation
- `states`: the shared reference states pooled from reference episodes
- `blocks`: the |R| >= tau blocks, the self and task masks and the display order
- `matching`: neuron families by Hungarian matching and their persistence
- `selection`: a checkpoint's self and task pools per layer (what the interventions pick units from)
- `runs`, `structure`, `rows`: a set of runs' tau-independent structure, then each tau's tables
- `errors`: AnalysisError, the one-line error of all of them

Nothing here imports the analysis app (selfexp.analysis) or matplotlib.
"""
