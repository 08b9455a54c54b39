// LeakSanitizer's built-in suppressions, linked into every program of a sanitizer or fuzzer build
// (CMakeLists.txt), so the prism processes the tests start carry them without an environment.
//
// OpenImageIO 2.4's PNG reader builds its error message as a std::string in PngReadCallback and
// then png_error() longjmps out of the callback, skipping the string's destructor: 31 bytes per
// truncated PNG, in OIIO, not prism (HardeningFiles.TruncatedTexturesAreAnErrorNamingTheFile reads
// one). The entry names that one function, so a leak anywhere else still fails.
extern "C" const char* __lsan_default_suppressions() {
  return "leak:OpenImageIO_v2_4::PNGInput::PngReadCallback\n";
}
