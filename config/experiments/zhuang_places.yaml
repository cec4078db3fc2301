# Seed 004 (Zhuang et al., section V): laser place recognition on 30 synthetic rooms (the paper's
# office building is not public) — persons standing and walking, the tolerance test, rooms not in
# the database. Not a recon job: `make reproduce` runs the benchmark program below with these
# arguments and puts its tables in its README.
title: Laser place recognition (seed 004)
note: Synthetic rooms stand in for the paper's office building; the last column of each table is the paper's figure.
benchmark: retrieval_places
args: --sizes 30
