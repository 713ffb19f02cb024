// The barometer front end: pressure to height, the reference at initialisation, per-slot averages.
#include <gtest/gtest.h>

#include <cmath>

#include "mrio/estimators/common/barometer.h"

namespace mrio {
namespace {

constexpr double kScaleHeight = 8.3144598 * 288.15 / (9.80665 * 0.0289644);  // ~8434 m

PressureSample reading(double t_s, double height_m, double site_pa = 95000.0) {
  PressureSample p;
  p.t = fromSeconds(100.0 + t_s);
  p.pressure_pa = site_pa * std::exp(-height_m / kScaleHeight);
  return p;
}

TEST(Barometer, PressureHeightIsTheIsothermalFormula) {
  EXPECT_NEAR(pressureHeight(101325.0), 0.0, 1e-12);
  // Near sea level 1 Pa is ~8.3 cm: 12 Pa lower is ~1 m higher.
  EXPECT_NEAR(pressureHeight(101313.0), 0.999, 0.002);
  for (double h : {-50.0, 3.0, 800.0})
    EXPECT_NEAR(pressureHeight(95000.0 * std::exp(-h / kScaleHeight), 95000.0), h, 1e-9);
}

// The reference is the mean of the last reference_s of readings before the initialisation, where the
// body is at z_body; readings older than that do not count, and later ones are measurements.
TEST(Barometer, ReferenceAtInitialisationThenSlotAverages) {
  BaroOptions o;
  o.reading_sigma = 1.0;
  o.slot_sigma_min = 0.2;
  o.reference_s = 2.0;
  BaroAltimeter baro(o);
  for (int k = 0; k < 500; ++k) EXPECT_TRUE(baro.add(reading(0.02 * k, k < 300 ? 50.0 : 3.0)));  // to 9.98 s
  EXPECT_FALSE(baro.referenced());
  // At t = 10 s the readings since 8 s read 3 m; the body is at height 1 m then.
  ASSERT_TRUE(baro.setReference(fromSeconds(110.0), 1.0));
  EXPECT_EQ(baro.referenceReadings(), 100);
  // Readings after the reference: 2 m higher than at the reference, i.e. the body at 3 m.
  for (int k = 1; k <= 4; ++k) baro.add(reading(10.0 + 0.02 * k, 5.0));
  const std::optional<BaroHeight> h = baro.take(fromSeconds(110.05), 0.0);
  ASSERT_TRUE(h);
  EXPECT_EQ(h->readings, 2);  // 10.02 and 10.04 s; the later two wait for the next slot
  EXPECT_NEAR(h->z, 3.0, 1e-9);
  EXPECT_NEAR(h->sigma, 1.0 / std::sqrt(2.0), 1e-12);
  const std::optional<BaroHeight> next = baro.take(fromSeconds(110.1), 0.0);
  ASSERT_TRUE(next);
  EXPECT_EQ(next->readings, 2);
  EXPECT_FALSE(baro.take(fromSeconds(110.2), 0.0));  // nothing new
  // Many readings in one slot: the sigma floor holds (slow pressure wander is not white).
  for (int k = 0; k < 100; ++k) baro.add(reading(11.0 + 0.001 * k, 5.0));
  EXPECT_DOUBLE_EQ(baro.take(fromSeconds(112.0), 0.0)->sigma, 0.2);
}

TEST(Barometer, WithoutReadingsBeforeInitialisationTheFirstSlotSetsTheReference) {
  BaroAltimeter baro{BaroOptions{}};
  EXPECT_FALSE(baro.setReference(fromSeconds(100.0), 0.0));
  baro.add(reading(0.5, 7.0));
  EXPECT_FALSE(baro.take(fromSeconds(100.6), 0.4));  // sets the reference: the body at 0.4 m reads 7 m
  EXPECT_TRUE(baro.referenced());
  baro.add(reading(0.7, 8.0));
  EXPECT_NEAR(baro.take(fromSeconds(100.8), 0.0)->z, 1.4, 1e-9);
}

// A driver publishing hPa where FluidPressure says Pa reads 1000 "Pa": 100x too small a pressure
// change per metre. Such a reference is refused, and no height comes out.
TEST(Barometer, AReferenceInHectopascalIsNotFused) {
  BaroAltimeter baro{BaroOptions{}};
  for (int k = 0; k < 50; ++k) {
    PressureSample p = reading(0.02 * k, 0.0);
    p.pressure_pa /= 100.0;
    baro.add(p);
  }
  ASSERT_TRUE(baro.setReference(fromSeconds(101.0), 0.0));
  EXPECT_TRUE(baro.implausible());
  EXPECT_NEAR(baro.referencePressure(), 950.0, 1e-6);
  PressureSample p = reading(1.5, 10.0);
  p.pressure_pa /= 100.0;
  baro.add(p);
  EXPECT_FALSE(baro.take(fromSeconds(102.0), 0.0));
  BaroAltimeter pa{BaroOptions{}};
  pa.add(reading(0.5, 0.0));
  ASSERT_TRUE(pa.setReference(fromSeconds(101.0), 0.0));
  EXPECT_FALSE(pa.implausible());
}

TEST(Barometer, InvalidReadingsAreRefused) {
  BaroAltimeter baro{BaroOptions{}};
  PressureSample bad;
  bad.t = fromSeconds(1.0);
  for (double p : {0.0, -5.0, std::nan(""), HUGE_VAL}) {
    bad.pressure_pa = p;
    EXPECT_FALSE(baro.add(bad)) << p;
  }
  EXPECT_FALSE(baro.setReference(fromSeconds(2.0), 0.0));
  BaroOptions o;
  o.reference_s = 0.0;
  EXPECT_NE(o.validate().find("reference_s"), std::string::npos);
  EXPECT_EQ(BaroOptions{}.validate(), "");
}

}  // namespace
}  // namespace mrio
