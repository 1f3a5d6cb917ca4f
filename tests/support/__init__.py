"""What many test modules share: free ports, the backend as a process, plans and fields to drive."""
