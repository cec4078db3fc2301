// libFuzzer target: the stage manifest reader (pipeline/io/manifest.cc ReadManifest), which every
// freshness check, `recon status` and `recon verify` run on <stage dir>/manifest.yaml. The input is
// the manifest's text; seeds are real manifests of a small run (fuzz/seeds/manifest_fuzz).
#include "fuzz/fuzz_file.h"
#include "pipeline/core/error.h"
#include "pipeline/io/manifest.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  recon_fuzz::WriteScratch("manifest.yaml", data, size);
  try {
    const recon::Manifest m = recon::ReadManifest(recon_fuzz::ScratchDir());
    (void)recon::CanonicalManifestText(m);  // the digest's text: every field read back
  } catch (const recon::ReconError&) {
  }
  return 0;
}
