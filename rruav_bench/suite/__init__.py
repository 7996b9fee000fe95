"""The benchmark suite over the methods: run configuration (:mod:`.runconfig`),
one run (:mod:`.runner`), sweeps (:mod:`.sweep`), ablation files
(:mod:`.ablation`), evaluation on held-out layouts (:mod:`.evaluation`), the
results folder (:mod:`.results`), statistics (:mod:`.stats`) and the kill
harness (:mod:`.chaos`)."""
