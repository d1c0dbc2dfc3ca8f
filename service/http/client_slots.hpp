// A per-client bound on requests in progress at once, for routes whose answers cost the server much (a
// DICOMweb frames answer decodes and encodes images): one client cannot take every HTTP thread and the
// memory of many answers at a time, while others keep being served. Clients are told apart by address.
// Thread-safe.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

namespace scalestain {

class ClientSlots {
public:
    explicit ClientSlots(std::size_t per_client);  // 0 is taken as 1

    // One of `client`'s slots, held until the returned handle (and every copy of it) is gone; null when
    // the client holds all of them already. A handle may outlive this object.
    std::shared_ptr<void> try_take(const std::string& client);
    std::size_t per_client() const noexcept;

private:
    struct State;
    std::shared_ptr<State> state_;
};

}  // namespace scalestain
