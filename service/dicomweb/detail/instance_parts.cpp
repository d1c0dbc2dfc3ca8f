#include "service/dicomweb/detail/instance_parts.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <memory>
#include <span>
#include <string_view>

#include "dicom/core/transfer_syntax.hpp"
#include "dicom/read/instance_transcoder.hpp"
#include "pipeline/base/scoped_fd.hpp"
#include "pipeline/base/storage_files.hpp"
#include "service/dicomweb/detail/instance_negotiation.hpp"
#include "service/dicomweb/detail/pushed_pieces.hpp"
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

bool can_transcode(const std::string& stored_ts, const std::string& wanted_ts) {
    return is_transcode_target(wanted_ts) && transfer_syntax_kind(stored_ts) != PixelEncoding::Unsupported;
}

Pieces transcoded_pieces(const std::string& path, const std::string& ts) {
    return pushed_pieces([path, ts](const PushSink& sink) {
        transcode_instance(path, ts, [&sink](std::span<const std::uint8_t> bytes) {
            sink(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
        });
    });
}

Pieces instance_parts(std::vector<InstancePart> parts) {
    struct State {
        std::vector<InstancePart> parts;
        std::size_t next = 0;  // the part to open next
        Pieces body;           // of the part being sent
        bool closed = false;
    };
    auto s = std::make_shared<State>();
    s->parts = std::move(parts);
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
                s->body = p.send_ts == p.stored_ts ? file_pieces(p.path) : transcoded_pieces(p.path, p.send_ts);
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
