#include "data/dataset.h"

#include <mutex>

#include "runtime/error.h"

namespace coamd::data {

std::string describe(const LoadReport& report, int max_reasons) {
  std::string text = std::to_string(report.ids) + " ids, " + std::to_string(report.filtered_by_length) +
                     " clips or sub-clips filtered by length, " + std::to_string(report.skipped.size()) +
                     " malformed or missing items skipped\n";
  for (size_t i = 0; i < report.skipped.size() && i < static_cast<size_t>(max_reasons); ++i)
    text += "  skipped: " + report.skipped[i] + "\n";
  if (report.skipped.size() > static_cast<size_t>(max_reasons))
    text += "  ... and " + std::to_string(report.skipped.size() - max_reasons) + " more\n";
  return text;
}

namespace {

std::mutex& policy_mutex() {
  static std::mutex m;
  return m;
}
BadDataPolicy& policy() {
  static BadDataPolicy p;
  return p;
}

}  // namespace

void set_bad_data_policy(const BadDataPolicy& p) {
  std::lock_guard<std::mutex> lock(policy_mutex());
  policy() = p;
}

void report_bad_data(const LoadReport& report, const std::string& what) {
  if (report.skipped.empty()) return;
  std::lock_guard<std::mutex> lock(policy_mutex());
  const std::string summary = what + ": " + std::to_string(report.skipped.size()) +
                              " unreadable item(s) (of " + std::to_string(report.ids) + " ids)";
  std::string reasons;
  for (size_t i = 0; i < report.skipped.size() && i < 10; ++i) reasons += "\n  " + report.skipped[i];
  if (report.skipped.size() > 10) reasons += "\n  ... and " + std::to_string(report.skipped.size() - 10) + " more";
  if (policy().strict) fail(Status::format_error, summary + " with --strict:" + reasons);
  if (policy().warnings) *policy().warnings << "warning: " << summary << " skipped:" << reasons << "\n";
}

}  // namespace coamd::data
