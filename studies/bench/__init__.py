"""The benchmark (`python -m studies.bench`): kernels, T1 and its equal-accuracy comparison, the large
scene, the targets report; each part a module of its own."""
