// A minimal libmodbus client for the integration tests: reads registers and
// prints them as decimal numbers on one line.
//   modbus_read_block HOST PORT FC ADDR COUNT     (FC 3 = holding, 4 = input)
// Exit 0 on success, 1 on a Modbus error (message on stderr), 2 on bad usage.
#include <modbus/modbus.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(stderr, "usage: %s HOST PORT FC(3|4) ADDR COUNT\n", argv[0]);
    return 2;
  }
  const int port = std::atoi(argv[2]), fc = std::atoi(argv[3]), addr = std::atoi(argv[4]), count = std::atoi(argv[5]);
  if ((fc != 3 && fc != 4) || count < 1 || count > 125) return 2;
  modbus_t* ctx = modbus_new_tcp(argv[1], port);
  if (!ctx) return 1;
  modbus_set_response_timeout(ctx, 2, 0);
  if (modbus_connect(ctx) != 0) {
    std::fprintf(stderr, "connect: %s\n", modbus_strerror(errno));
    modbus_free(ctx);
    return 1;
  }
  std::vector<std::uint16_t> regs(static_cast<std::size_t>(count));
  const int n = fc == 4 ? modbus_read_input_registers(ctx, addr, count, regs.data())
                        : modbus_read_registers(ctx, addr, count, regs.data());
  int rc = 0;
  if (n != count) {
    std::fprintf(stderr, "read: %s\n", modbus_strerror(errno));
    rc = 1;
  } else {
    for (int i = 0; i < count; ++i)
      std::printf("%s%u", i ? " " : "", static_cast<unsigned>(regs[static_cast<std::size_t>(i)]));
    std::printf("\n");
  }
  modbus_close(ctx);
  modbus_free(ctx);
  return rc;
}
