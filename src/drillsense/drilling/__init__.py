"""Real drilling: the layers along the axis, the bit, the cutting law, the feed, the gearbox,
the stop. Each module owns its scenario section; ``feed.step`` runs them in the kernel."""
