// recon-align-pairs: thin CLI shell over the align_pairs stage (stages/registry.h StageMain).
#include "stages/registry.h"

int main(int argc, char** argv) { return recon::StageMain("align_pairs", argc, argv); }
