"""The paper's analysis figures, drawn with matplotlib's object API (no pyplot state, Agg canvas), one module per
figure family: `subnetworks` (Fig. 2 alluvial flows, Fig. 3 reordered co-activation over per-neuron persistence,
the S5-style overlay), `cycles` (Fig. 4 persistence and size across cycles, Fig. 5 change heatmaps), `tau` (S1/S2
tau sensitivity), `conditions` (continual against each control), `transfers` (freeze and lesion transfers);
`style` holds the colours and the PNG rendering they share.
"""
