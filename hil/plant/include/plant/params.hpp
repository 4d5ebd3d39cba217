// The true parameters of one plant run, and how to set them from `key=value` strings.
#pragma once

#include <string>

#include "plant_params.hpp"

namespace plant
{

// struct Params, each parameter with the plant's default, is generated from hil/msg/run.toml.

// Sets one field from its name and text ("a,b,c" for a vector). Returns an error message,
// empty on success.
std::string set_param(Params &p, const std::string &key, const std::string &value);

// Checks the values a run cannot start with; returns an error message, empty if fine.
std::string validate(const Params &p);

// The whole of `text` as a finite number (strtod's syntax); false for anything else.
bool parse_finite(const std::string &text, double &out);

} // namespace plant
