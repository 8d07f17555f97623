#include "sphered/measure/segment.hpp"
