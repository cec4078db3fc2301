// recon-filter-correspondences: thin CLI shell over the filter_correspondences stage.
#include "stages/registry.h"

int main(int argc, char** argv) { return recon::StageMain("filter_correspondences", argc, argv); }
