#pragma once
// Doppler quantisation: TI radars report Doppler in FFT bins (~0.12 m/s). Rounding to bins that
// are wide against the noise biases least squares by up to ~1 % of speed; solvers that know the bin
// treat each value as an interval instead.
#include <string>
#include <vector>

#include "mrio/core/types.h"

namespace mrio {

/// The bin width of a scan's Doppler values, or 0 when they are not quantised. `known` is the bin
/// seen before on this radar (0: none): kept while the values stay multiples of it. Detection:
/// every value an integer multiple of the smallest non-zero one, and some value two or more of it.
double detectDopplerBin(const std::vector<RadarPoint>& points, double known);

/// Mean of N(mu, s^2) given that it fell into [y - bin/2, y + bin/2] (the E-step of an EM solve).
double binnedDopplerMean(double y, double bin, double mu, double s);

/// Static clutter removal empties the zero-Doppler bin [zero - bin/2, zero + bin/2], so a slow
/// target is reported only when its noise pushed it out: the values that remain are biased away
/// from zero, and a solve on them overestimates speed (0.1-0.5 % in simulated tunnels). The
/// likelihood of a value given that it was reported is P(bin) / (1 - P(zero bin)); in an EM solve
/// on conditional means, the second factor adds this term to the point's expected Doppler.
double zeroBinSelectionShift(double zero, double bin, double mu, double s);

/// Whether a quantised scan (bin > 0) of a radar comes from static clutter removal that empties the
/// zero bin, under `mode` (ego_velocity.zero_bin): removed, kept, or auto = until one of the radar's
/// scans holds a zero-Doppler point (`zero_seen`, per radar, updated here).
bool zeroBinRemoved(const std::string& mode, double bin, const std::vector<RadarPoint>& points,
                    char* zero_seen);

}  // namespace mrio
