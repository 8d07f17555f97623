#include "sphered/measure/sphere.hpp"
