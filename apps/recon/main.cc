// recon: the driver (`recon run`, `status`, `eval`, `defaults`, `stages`); apps/cli/cli.h.
#include "apps/cli/cli.h"

int main(int argc, char** argv) { return recon::ReconMain(argc, argv); }
