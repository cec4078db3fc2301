// recon-cache-features: thin CLI shell over the cache_features stage (stages/registry.h StageMain).
#include "stages/registry.h"

int main(int argc, char** argv) { return recon::StageMain("cache_features", argc, argv); }
