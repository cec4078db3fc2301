# Seed 004 (Zhuang et al., section V): laser place recognition on 30 synthetic rooms (the paper's
# office building is not public) — persons standing and walking, the tolerance test, rooms not in
# the database. Not a recon job: `make reproduce` runs the benchmark program below with these
# arguments and puts its tables (which carry the paper's figures in their last column) in the README.
benchmark: retrieval_places
args: --sizes 30
