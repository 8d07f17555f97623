#include "sphered/measure/zernike.hpp"
