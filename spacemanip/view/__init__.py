"""What a run looks like: its figures (:mod:`~spacemanip.view.plots`) and its 3D replay
(:mod:`~spacemanip.view.replay`)."""
