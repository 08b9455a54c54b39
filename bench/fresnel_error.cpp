// Schlick's approximation against the exact dielectric Fresnel reflectance (core/shading/fresnel.h),
// seen from air, for water, glass and diamond. Writes a CSV of both and their absolute and relative
// difference every 0.5 degrees from 0 to 90 (for bench/fresnel_error.gp), and prints the largest
// errors, found on a 0.001 degree sweep, to stderr (the table in docs/models.md).
//
//   build/bench/fresnel_error > build/fresnel_error.csv
//   gnuplot -e "csv='build/fresnel_error.csv'; out='docs/images/fresnel_schlick_error.png'" bench/fresnel_error.gp
#include "core/shading/fresnel.h"

#include <cmath>
#include <cstdio>

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr float kIors[] = {1.33f, 1.5f, 2.4f};

struct Errors {
  double absolute, relative;
};

Errors errorsAt(double degrees, float ior) {
  const float c = float(std::cos(degrees * kPi / 180.0));
  const double exact = prism::shading::fresnelDielectric(c, 1.0f, ior);
  const double schlick = prism::shading::fresnelSchlick(c, 1.0f, ior);
  const double absolute = std::fabs(schlick - exact);
  return {absolute, exact > 0 ? absolute / exact : 0.0};
}

}  // namespace

int main() {
  std::printf("angle_deg");
  for (float n : kIors) std::printf(",exact_%g,schlick_%g,abs_error_%g,rel_error_%g", n, n, n, n);
  std::printf("\n");
  for (int i = 0; i <= 180; ++i) {
    const double degrees = 0.5 * i;
    std::printf("%.1f", degrees);
    for (float n : kIors) {
      const float c = float(std::cos(degrees * kPi / 180.0));
      const Errors e = errorsAt(degrees, n);
      std::printf(",%.7f,%.7f,%.7f,%.7f", prism::shading::fresnelDielectric(c, 1.0f, n),
                  prism::shading::fresnelSchlick(c, 1.0f, n), e.absolute, e.relative);
    }
    std::printf("\n");
  }

  // Schlick runs low at middle angles and high toward grazing; each side's worst, and where they cross.
  std::fprintf(stderr, "%-5s %-8s %-22s %-22s %-9s %s\n", "n", "F0", "Schlick low by", "Schlick high by", "crossing",
               "max relative error");
  for (float n : kIors) {
    double low = 0, lowAt = 0, high = 0, highAt = 0, crossing = 0, relative = 0, relativeAt = 0, previous = 0;
    for (int i = 1; i < 90000; ++i) {
      const double degrees = 0.001 * i;
      const float c = float(std::cos(degrees * kPi / 180.0));
      const double signedError =
          double(prism::shading::fresnelSchlick(c, 1.0f, n)) - prism::shading::fresnelDielectric(c, 1.0f, n);
      if (-signedError > low) low = -signedError, lowAt = degrees;
      if (signedError > high) high = signedError, highAt = degrees;
      if (previous < 0 && signedError >= 0) crossing = degrees;
      if (signedError != 0) previous = signedError;
      const Errors e = errorsAt(degrees, n);
      if (e.relative > relative) relative = e.relative, relativeAt = degrees;
    }
    std::fprintf(stderr, "%-5g %-8.5f %.5f at %6.2f deg   %.5f at %6.2f deg   %5.2f deg  %5.2f%% at %5.2f deg\n", n,
                 prism::shading::fresnelF0(1.0f, n), low, lowAt, high, highAt, crossing, 100 * relative, relativeAt);
  }
  return 0;
}
