#include "service/http/client_slots.hpp"

#include <algorithm>
#include <mutex>
#include <unordered_map>

namespace scalestain {

struct ClientSlots::State {
    std::size_t per_client;
    std::mutex mutex;
    std::unordered_map<std::string, std::size_t> taken;  // only clients holding slots
};

ClientSlots::ClientSlots(std::size_t per_client) : state_(std::make_shared<State>()) {
    state_->per_client = std::max<std::size_t>(per_client, 1);
}

std::shared_ptr<void> ClientSlots::try_take(const std::string& client) {
    {
        std::lock_guard lock(state_->mutex);
        std::size_t& n = state_->taken[client];
        if (n >= state_->per_client) return nullptr;
        ++n;
    }
    // The handle gives the slot back when its last copy goes; it keeps the state alive until then.
    // The pointer is only there to make the handle non-null; nothing is deleted through it.
    return std::shared_ptr<void>(state_.get(), [state = state_, client](void*) {
        std::lock_guard lock(state->mutex);
        const auto it = state->taken.find(client);
        if (it != state->taken.end() && --it->second == 0) state->taken.erase(it);
    });
}

std::size_t ClientSlots::per_client() const noexcept { return state_->per_client; }

}  // namespace scalestain
