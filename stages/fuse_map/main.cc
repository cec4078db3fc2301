// recon-fuse-map: thin CLI shell over the fuse_map stage (stages/registry.h StageMain).
#include "stages/registry.h"

int main(int argc, char** argv) { return recon::StageMain("fuse_map", argc, argv); }
