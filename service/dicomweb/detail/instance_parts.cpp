#include "service/dicomweb/detail/instance_parts.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <memory>

#include "pipeline/base/error.hpp"
#include "pipeline/base/scoped_fd.hpp"
#include "pipeline/base/storage_files.hpp"
#include "service/dicomweb/detail/instance_negotiation.hpp"
#include "service/dicomweb/detail/web_common.hpp"
#include "service/dicomweb/multipart.hpp"

namespace scalestain::dicomweb {

Pieces file_pieces(const std::string& path) {
    // Opened at the first piece: a part is only opened when its turn comes.
    auto file = std::make_shared<ScopedFd>();
    return [path, file]() -> std::string {
        if (file->fd < 0) {
            file->fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
            if (file->fd < 0) throw_errno("cannot open", path, errno);
        }
        std::string piece(kPieceBytes, '\0');
        std::size_t filled = 0;
        while (filled < piece.size()) {
            const ssize_t n = ::read(file->fd, piece.data() + filled, piece.size() - filled);
            if (n < 0) {
                if (errno == EINTR) continue;
                throw_errno("cannot read", path, errno);
            }
            if (n == 0) break;
            filled += std::size_t(n);
        }
        piece.resize(filled);
        return piece;
    };
}

Pieces instance_parts(std::vector<InstancePart> parts, TranscodedPieces transcoded) {
    struct State {
        std::vector<InstancePart> parts;
        TranscodedPieces transcoded;
        std::size_t next = 0;  // the part to open next
        Pieces body;           // of the part being sent
        bool closed = false;
    };
    auto s = std::make_shared<State>();
    s->parts = std::move(parts);
    s->transcoded = std::move(transcoded);
    return [s]() -> std::string {
        std::string out;
        for (;;) {
            if (s->body) {
                std::string piece = s->body();
                if (!piece.empty()) {
                    if (out.empty()) return piece;
                    return out += piece;
                }
                s->body = nullptr;  // closes the file before the next one opens
                out += "\r\n";
            }
            if (s->next < s->parts.size()) {
                const InstancePart& p = s->parts[s->next++];
                append_part_head(out, kBoundary, std::string(kDicomMediaType) + "; transfer-syntax=" + p.send_ts,
                                 p.location);
                if (p.send_ts == p.stored_ts) s->body = file_pieces(p.path);
                else if (s->transcoded) s->body = s->transcoded(p.path, p.send_ts);
                else throw Error(ErrorCode::Internal, "no transcoder for " + p.path + " to " + p.send_ts);
                continue;
            }
            if (!s->closed) {
                s->closed = true;
                close_multipart(out, kBoundary);
            }
            return out;
        }
    };
}

}  // namespace scalestain::dicomweb
