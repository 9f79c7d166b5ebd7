// Small file helpers shared by the data readers and writers: whole-file reads and atomic writes
// (a reader never sees a half-written file: data goes to a temp file in the same directory, then
// rename(), which is atomic on POSIX file systems).
#pragma once

#include <string>
#include <vector>

namespace coamd::data {

// The whole file as bytes; Status::io_error naming the path when it cannot be read.
std::string read_file(const std::string& path);

// Writes bytes to path through "<path>.tmp.<pid>.<n>" + rename; creates no directories.
void write_file_atomic(const std::string& path, const std::string& bytes);

// Creates the directory and its parents (io_error when that fails).
void make_dirs(const std::string& path);

// Lines without their terminator ("\n" or "\r\n"); a final line without "\n" is kept.
std::vector<std::string> split_lines(const std::string& text);

// Splits on one separator character, keeping empty fields.
std::vector<std::string> split(const std::string& text, char separator);

std::string trim(const std::string& text);

}  // namespace coamd::data
