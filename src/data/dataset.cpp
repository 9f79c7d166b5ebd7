#include "data/dataset.h"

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

}  // namespace coamd::data
