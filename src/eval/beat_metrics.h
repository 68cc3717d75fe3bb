// Beat-tracking evaluation: a port of mir_eval.beat (Davies, Degara & Plumbley 2009, as
// craffel/mir_eval implements it): F-measure (70 ms window), Cemgil, Goto, McKinney P-score,
// the continuity metrics CMLc / CMLt / AMLc / AMLt and the information gain.
//
//   df::eval::BeatScores s = df::eval::evaluate_beats(reference_s, estimated_s);  // trims < 5 s
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace df::eval {

struct BeatScores {
  double f_measure = 0;
  double cemgil = 0;
  double cemgil_best_metric_level = 0;
  double goto_score = 0;
  double p_score = 0;
  double cmlc = 0;  // Correct Metric Level Continuous
  double cmlt = 0;  // Correct Metric Level Total
  double amlc = 0;  // Any Metric Level Continuous
  double amlt = 0;  // Any Metric Level Total
  double information_gain = 0;
  // (mir_eval name, value) in mir_eval.beat.evaluate's order.
  std::vector<std::pair<std::string, double>> named() const;
};

// ref: mir_eval.beat.trim_beats: drops beats before min_beat_time_s.
std::vector<double> trim_beats(const std::vector<double>& beats_s, double min_beat_time_s = 5.0);

// ref: mir_eval.beat.validate: throws df::input_error (naming `what`) for negative, non-finite,
// decreasing times or times above 30000 s.
void validate_beats(const std::vector<double>& beats_s, const std::string& what);

// The single metrics (no trimming; inputs sorted, seconds). Empty inputs score 0; the metrics
// that need intervals score 0 with fewer than 2 beats, as in mir_eval.
double f_measure(const std::vector<double>& ref, const std::vector<double>& est, double window_s = 0.07);
std::pair<double, double> cemgil(const std::vector<double>& ref, const std::vector<double>& est,
                                 double sigma_s = 0.04);
double goto_score(const std::vector<double>& ref, const std::vector<double>& est,
                  double threshold = 0.35, double mu = 0.2, double sigma = 0.2);
double p_score(const std::vector<double>& ref, const std::vector<double>& est, double threshold = 0.2);
struct Continuity {
  double cmlc = 0, cmlt = 0, amlc = 0, amlt = 0;
};
Continuity continuity(const std::vector<double>& ref, const std::vector<double>& est,
                      double phase_threshold = 0.175, double period_threshold = 0.175);
double information_gain(const std::vector<double>& ref, const std::vector<double>& est, int bins = 41);

// ref: mir_eval.beat.evaluate: trims both sequences at min_beat_time_s (5 s; pass 0 for none),
// then computes every metric above.
BeatScores evaluate_beats(const std::vector<double>& reference_s, const std::vector<double>& estimated_s,
                          double min_beat_time_s = 5.0);

}  // namespace df::eval
