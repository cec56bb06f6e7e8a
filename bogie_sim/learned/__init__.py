"""Training of the learned seam segmenter (``pipeline.methods.learned``) on testbed data sets; needs ``bogie-sim[train]``."""
