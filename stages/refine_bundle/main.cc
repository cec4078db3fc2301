// recon-refine-bundle: thin CLI shell over the refine_bundle stage (stages/registry.h StageMain).
#include "stages/registry.h"

int main(int argc, char** argv) { return recon::StageMain("refine_bundle", argc, argv); }
