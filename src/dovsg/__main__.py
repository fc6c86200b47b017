from dovsg.cli import entry

entry()
