#pragma once
// Wiring of the status page (http/) to the daemon's parts: which camera, which
// Modbus server, which configuration summary. Kept out of daemon.cpp so the
// main loop only starts and stops it.
#include <memory>

#include "app/config.hpp"
#include "http/server.hpp"

namespace sphered {
class Runtime;
class ModbusServer;

// Starts the server (StartupError if it cannot bind). `runtime`, `modbus`
// (may be null) and `cfg` must outlive the returned server.
std::unique_ptr<HttpServer> start_status_page(const Config& cfg, ResultStore& results, const StatusBoard& status,
                                              const Runtime& runtime, const ModbusServer* modbus);

}  // namespace sphered
