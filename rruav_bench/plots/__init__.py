"""Figures as functions of the results data: Fig. 5 and Fig. 6 and the
comparison (:mod:`.figures`), the ablation figures (:mod:`.ablation`) and replay
GIFs (:mod:`.replay`)."""
