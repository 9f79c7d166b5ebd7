// Text helpers shared by the data readers (whole-file reads and atomic writes are io/atomic_file.h).
#pragma once

#include <string>
#include <vector>

namespace coamd::data {

// Creates the directory and its parents (io_error when that fails).
void make_dirs(const std::string& path);

// Lines without their terminator ("\n" or "\r\n"); a final line without "\n" is kept.
std::vector<std::string> split_lines(const std::string& text);

// Splits on one separator character, keeping empty fields.
std::vector<std::string> split(const std::string& text, char separator);

std::string trim(const std::string& text);

// The offset of the first byte that is not part of well-formed UTF-8 (no overlong forms,
// surrogates or code points above U+10FFFF), or npos when all of `text` is.
size_t invalid_utf8_at(const std::string& text);

}  // namespace coamd::data
