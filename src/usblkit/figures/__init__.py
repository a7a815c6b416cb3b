"""Matplotlib figures of usblkit (the paper's Figs 3-9 and beyond), built with the Agg backend."""
