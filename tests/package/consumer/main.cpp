#include <iostream>
#include <vpr/core/hamming.hpp>
#include <vpr/io/descriptor_io.hpp>

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const auto set = vpr::io::read_set(argv[1]);
  std::size_t n = 0;
  for (const auto& image : set.images) n += image.size();
  std::cout << set.header.descriptor << " " << set.header.descriptor_bits << " " << set.images.size() << " " << n << " "
            << vpr::hamming::active().name << "\n";
}
