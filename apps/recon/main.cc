// recon: the driver. `recon run JOB.yaml [--until S] [--from S] [--only S]`, `recon status JOB.yaml`,
// `recon defaults`, `recon stages`. See stages/registry.h.
#include "stages/registry.h"

int main(int argc, char** argv) { return recon::ReconMain(argc, argv); }
