#include "sphered/sim/renderer.hpp"
