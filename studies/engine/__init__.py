"""The machinery the studies share: cases and their cache keys (`cases`), executors, the sweep and its
cache (`sweep`), the kernel warm-up, report writers, GCI, and the T1/T2 steel-beam case family."""
