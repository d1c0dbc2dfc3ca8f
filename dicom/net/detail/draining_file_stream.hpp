// Private to the dicom/ module (includes DCMTK): the stream a C-STORE data set is received into. Unlike
// DcmOutputFileStream it never reports a failed write to DCMTK: after the first failure (a full disk) it
// drops the rest, so that DIMSE_receiveDataSetInFile still reads every PDV of the data set and the
// association stays usable for the failure status and the next instance. The failure is read afterwards.
#pragma once

#include <string>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcostrma.h>

namespace scalestain {

// Writes straight to a file descriptor; remembers the errno of the first failure and drops bytes after it.
class DrainingFileConsumer final : public DcmConsumer {
public:
    // Opens `path` (which must exist) for appending; a file that cannot be opened is a failure from the
    // first byte on. With `earlier_error` != 0 nothing is opened and every byte is dropped: the file
    // already failed (its meta header could not be written).
    DrainingFileConsumer(const std::string& path, int earlier_error);
    ~DrainingFileConsumer() override;  // closes, ignoring errors: call close() to see them
    DrainingFileConsumer(const DrainingFileConsumer&) = delete;
    DrainingFileConsumer& operator=(const DrainingFileConsumer&) = delete;

    OFBool good() const override { return OFTrue; }
    OFCondition status() const override { return EC_Normal; }
    OFBool isFlushed() const override { return OFTrue; }
    offile_off_t avail() const override;
    offile_off_t write(const void* buf, offile_off_t buflen) override;  // always "writes" buflen bytes
    void flush() override {}

    // Closes the file (idempotent); a failed close counts as a failed write.
    void close();
    // errno of the first failed open, write or close; 0 while every byte has reached the file.
    int error() const { return error_; }

private:
    int fd_ = -1;
    int error_ = 0;
};

class DrainingFileStream final : public DcmOutputStream {
public:
    // See DrainingFileConsumer.
    DrainingFileStream(const std::string& path, int earlier_error)
        : DcmOutputStream(&consumer_), consumer_(path, earlier_error) {}
    void close() { consumer_.close(); }
    int error() const { return consumer_.error(); }

private:
    DrainingFileConsumer consumer_;  // constructed after the base, which only keeps its address
};

}  // namespace scalestain
