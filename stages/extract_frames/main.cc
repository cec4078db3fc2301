// recon-extract-frames: thin CLI shell over the extract_frames stage (stages/registry.h StageMain).
#include "stages/registry.h"

int main(int argc, char** argv) { return recon::StageMain("extract_frames", argc, argv); }
